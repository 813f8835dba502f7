from glob import glob

from setuptools import find_packages, setup

package_name = 'bubble_msgs_py'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    # Dependencies come from package.xml and requirements-cell.txt (on the cell) or
    # requirements.txt (off it).
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='bubble-cell developers',
    maintainer_email='bubble-cell@example.org',
    description='The bubble-cell interface contract: topic names, frames, QoS and units',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bag_record = bubble_msgs_py.bag_record_node:main',
            'bag_play = bubble_msgs_py.bag_play_node:main',
            'topic_echo = bubble_msgs_py.topic_echo_node:main',
            'depth_test_pattern = bubble_msgs_py.depth_test_pattern_node:main',
            'fault_injector = bubble_msgs_py.fault_injector_node:main',
        ],
    },
)
