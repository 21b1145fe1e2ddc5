from setuptools import find_packages, setup

PACKAGE = "seafuse_bags"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={PACKAGE: ["py.typed", "**/*.pt", "**/*.json", "**/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="SeaFuse developers",
    maintainer_email="dev@seafuse.example.com",
    description="SeaFuse bag tooling (record, play, info, import), the sensor simulator, and the shared ROS plumbing (message converters, diagnostics, parameters) used by every SeaFuse node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "seafuse = seafuse_bags.cli:main",
            "sensor_tf_node = seafuse_bags.nodes.sensor_tf_node:main",
        ],
    },
)
