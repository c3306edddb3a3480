from glob import glob

from setuptools import find_packages, setup

package_name = 'whisker_perception'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/models', glob('models/*.npz')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Whisker robot maintainers',
    maintainer_email='maintainers@whisker-robot.org',
    description='Whisker perception: histogram likelihoods, sequential Bayesian decisions, template '
    'classifiers, their nodes and train/evaluate tools.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'decision = whisker_perception.decision_node:main',
            'template_classifier = whisker_perception.template_classifier_node:main',
            'train = whisker_perception.cli:train_main',
            'evaluate = whisker_perception.cli:evaluate_main',
            'train_tracking = whisker_perception.cli:train_tracking_main',
            'evaluate_tracking = whisker_perception.cli:evaluate_tracking_main',
            'evaluate_protocols = whisker_perception.cli:evaluate_protocols_main',
            'train_templates = whisker_perception.cli:train_templates_main',
            'evaluate_templates = whisker_perception.cli:evaluate_templates_main',
        ],
    },
)
