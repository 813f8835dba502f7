from setuptools import find_packages, setup

package_name = 'bubble_experiments'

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
    description='The simulated cell harness: closed loops, experiments, demo, collection',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bubble_demo = bubble_experiments.demo:main',
            'pivoting_experiment = bubble_experiments.pivoting:main',
            'drawing_experiment = bubble_experiments.drawing:main',
            'dynamics_experiment = bubble_experiments.dynamics:main',
            'pivoting_cost_check = bubble_experiments.pivoting_cost_check:main',
            'tuning_sweep = bubble_experiments.tuning:main',
            'compare_runs = bubble_experiments.compare:main',
            'soak = bubble_experiments.soak:main',
        ],
    },
)
