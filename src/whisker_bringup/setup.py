from glob import glob

from setuptools import find_packages, setup

package_name = 'whisker_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/experiments', glob('config/experiments/*.yaml')),
        ('share/' + package_name + '/config/generate', glob('config/generate/*.yaml')),
        ('share/' + package_name + '/config/foxglove', glob('config/foxglove/*.json')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Whisker robot maintainers',
    maintainer_email='maintainers@whisker-robot.org',
    description='Launch files, recorder/player, demo and experiment runners of the whisker stack.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder = whisker_bringup.recorder_node:main',
            'player = whisker_bringup.player_node:main',
            'bag_reindex = whisker_bringup.bag.reindex:main',
            'launcher = whisker_bringup.launcher:main',
            'sweep = whisker_bringup.sweep_node:main',
            'demo = whisker_bringup.demo:main',
            'experiment = whisker_bringup.experiments.cli:main',
            'calibrate = whisker_bringup.experiments.calibrate:main',
            'generate = whisker_bringup.experiments.generate:main',
            'render_bag = whisker_bringup.bag_video:main',
            'viewer_bridge = whisker_bringup.viewer_bridge_node:main',
        ],
    },
)
