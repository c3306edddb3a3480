from setuptools import find_packages, setup

package_name = 'whisker_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Whisker robot maintainers',
    maintainer_email='maintainers@whisker-robot.org',
    description='Shared ROS 2 plumbing of the whisker stack: node runtime, parameters, QoS, package files.',
    license='Apache-2.0',
)
