from glob import glob

from setuptools import find_packages, setup

package_name = 'xy_stage'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Whisker robot maintainers',
    maintainer_email='maintainers@whisker-robot.org',
    description='XY positioning stage controller, minimal-impingement controller and the Evans 2010 trial protocol.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'xy_stage = xy_stage.stage_node:main',
            'mi_controller = xy_stage.mi_node:main',
            'trial_runner = xy_stage.trial_node:main',
            'plot_peak_map = xy_stage.peak_map:main',
            'run_trials = xy_stage.trials_cli:main',
        ],
    },
)
