"""ros2 launch whisker_bringup demo.launch.py [params_file:=my.yaml] [namespace:=robot1] [viewer:=true] [rows:=6]

Starts the 'demo' graph of config/graphs.yaml with config/demo.yaml (the pip-based equivalent:
`launcher demo`). viewer:=true adds the Foxglove viewer bridge (`launcher demo --viewer`);
rows:=N (1..6) simulates the G1 head with N rows of 4 whiskers (`launcher demo --set
sim.rows=N`, `demo --rows N`).
"""

from whisker_bringup.launch_support import ParameterArgument, generate_graph_launch_description

ROWS = ParameterArgument('rows', 'sim', 'rows', int, 'G1 rows of 4 whiskers, 1..6')


def generate_launch_description():
    return generate_graph_launch_description('demo', [ROWS])
