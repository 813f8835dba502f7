from setuptools import find_packages, setup

package_name = 'bubble_mppi'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    # Dependencies come from package.xml and requirements-cell.txt (on the cell) or
    # requirements.txt (off it).
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='bubble-cell developers',
    maintainer_email='bubble-cell@example.org',
    description='MPPI control through the membrane dynamics: task costs, action spaces, the',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller = bubble_mppi.controller_node:main',
            'replay = bubble_mppi.replay:main',
        ],
    },
)
