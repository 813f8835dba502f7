from glob import glob

from setuptools import find_packages, setup

package_name = 'bubble_dynamics'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        # the shipped checkpoints, so that the controller runs out of the box
        ('share/' + package_name + '/config/checkpoints', glob('config/checkpoints/*.pt')),
    ],
    # Dependencies come from package.xml and requirements-cell.txt (on the cell) or
    # requirements.txt (off it).
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='bubble-cell developers',
    maintainer_email='bubble-cell@example.org',
    description='Membrane dynamics: tactile encoder/decoder, PointNet object embedding, membrane',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'collector = bubble_dynamics.collector_node:main',
            'collector_feed = bubble_dynamics.collector_feed:main',
            'train = bubble_dynamics.train:main',
        ],
    },
)
