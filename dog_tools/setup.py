from setuptools import find_namespace_packages, setup

package_name = "dog_tools"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_namespace_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    package_data={package_name: []},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bionic Dog maintainers",
    maintainer_email="maintainers@bionic-dog.invalid",
    description="Tools of Bionic Dog: MCAP bag writer and reader, recorder, player and live 3D viewer (Foxglove).",
    license="Apache-2.0",
    entry_points={"console_scripts": ["dog-record = dog_tools.record_node:main", "dog-play = dog_tools.play_node:main", "dog-view = dog_tools.viewer_node:main"]},
)
