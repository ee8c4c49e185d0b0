from glob import glob

from setuptools import find_packages, setup

package_name = 'pgde_bench'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/params', glob('params/*.yaml')),
        ('share/' + package_name + '/data', ['pgde_bench/data/evogym_reference.json']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='PGDE developers',
    maintainer_email='pgde@example.org',
    description='PGDE experiments: the paper benchmark, run diagnostics, cost benches and the simulator studies.',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'bench = pgde_bench.bench:main',
        'guidance_check = pgde_bench.guidance_check:main',
        'ros_overhead = pgde_bench.ros_overhead:main',
        'ros_scaling = pgde_bench.ros_scaling:main',
        'image_cost = pgde_bench.image_cost:main',
        'bench_fidelity = pgde_bench.bench_fidelity:main',
        'calibrate = pgde_bench.calibrate:main',
    ]},
)
