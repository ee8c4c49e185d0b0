from glob import glob

from setuptools import find_packages, setup

package_name = 'pgde_evolver'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/params', glob('params/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='PGDE developers',
    maintainer_email='pgde@example.org',
    description='PGDE evolution loop, MCAP recording, resume, replay, report and the evolver node.',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'evolver = pgde_evolver.node:main',
        'replay = pgde_evolver.replay:main',
        'report = pgde_evolver.report:main',
    ]},
)
