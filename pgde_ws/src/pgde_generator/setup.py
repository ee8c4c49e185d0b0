from setuptools import find_packages, setup

package_name = 'pgde_generator'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The pretrained prior and its recipe/metrics; found via ament_index at run time.
        ('share/' + package_name + '/weights', ['weights/prior.pt', 'weights/prior.json']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='PGDE developers',
    maintainer_email='pgde@example.org',
    description='PGDE offspring generator: DDPM prior, preference regressor, guided sampling, generator node.',
    license='Apache-2.0',
    entry_points={'console_scripts': ['generator = pgde_generator.node:main']},
)
