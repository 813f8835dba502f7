from glob import glob

from setuptools import find_packages, setup

package_name = 'bubble_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/rviz', glob('rviz/*.rviz')),
    ],
    # Dependencies come from package.xml and requirements-cell.txt (on the cell) or
    # requirements.txt (off it).
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='bubble-cell developers',
    maintainer_email='bubble-cell@example.org',
    description="Bring-up of the real cell: the arm and gripper drivers' bridges and their "
                "safety gate, every node's parameter file and the launch files",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'arm_bridge = bubble_bringup.arm_bridge_node:main',
            'gripper_bridge = bubble_bringup.gripper_bridge_node:main',
            'calibrate_surface = bubble_bringup.calibrate_surface_node:main',
        ],
    },
)
