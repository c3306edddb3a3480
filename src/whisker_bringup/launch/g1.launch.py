"""ros2 launch whisker_bringup g1.launch.py [params_file:=my.yaml] [namespace:=robot1] [viewer:=true]

Starts the 'g1' graph of config/graphs.yaml with config/g1.yaml (the pip-based equivalent:
`launcher g1`). viewer:=true adds the Foxglove viewer bridge (`launcher g1 --viewer`).
"""

from whisker_bringup.launch_support import generate_graph_launch_description


def generate_launch_description():
    return generate_graph_launch_description('g1')
