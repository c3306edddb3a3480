"""ros2 launch whisker_bringup demo.launch.py [params_file:=my.yaml] [namespace:=robot1] [viewer:=true]

Starts the 'demo' graph of config/graphs.yaml with config/demo.yaml (the pip-based equivalent:
`launcher demo`). viewer:=true adds the Foxglove viewer bridge (`launcher demo --viewer`).
"""

from whisker_bringup.launch_support import generate_graph_launch_description


def generate_launch_description():
    return generate_graph_launch_description('demo')
