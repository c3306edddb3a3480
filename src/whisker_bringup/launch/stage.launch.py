"""ros2 launch whisker_bringup stage.launch.py [params_file:=my.yaml] [namespace:=robot1] [viewer:=true]

Starts the 'stage' graph of config/graphs.yaml with config/stage.yaml (the pip-based equivalent:
`launcher stage`). viewer:=true adds the Foxglove viewer bridge (`launcher stage --viewer`).
"""

from whisker_bringup.launch_support import generate_graph_launch_description


def generate_launch_description():
    return generate_graph_launch_description('stage')
