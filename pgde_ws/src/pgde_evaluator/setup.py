from glob import glob

from setuptools import find_packages, setup

package_name = 'pgde_evaluator'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/terrain', glob('pgde_evaluator/data/terrain/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='PGDE developers',
    maintainer_email='pgde@example.org',
    description='Voxel soft-body simulator, EvoGym-style tasks, PPO evaluation and the evaluator node.',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'bench_sim = pgde_evaluator.bench_sim:main',
        'evaluator = pgde_evaluator.node:main',
        'evaluate = pgde_evaluator.evaluate:main',
        'bench_ppo = pgde_evaluator.bench_ppo:main',
    ]},
)
