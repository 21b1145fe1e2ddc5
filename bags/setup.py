from setuptools import find_packages, setup

PACKAGE = "seafuse_bags"

setup(
    name=PACKAGE,
    version="0.1.0",
    # Three import packages: seafuse_common (no ROS; every package may import it), seafuse_ros (node
    # base, converters, launcher, CLI; imports seafuse_common only) and seafuse_bags (bag tooling, simulator).
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={
        pkg: ["py.typed", "**/*.pt", "**/*.json", "**/*.yaml"]
        for pkg in ("seafuse_bags", "seafuse_common", "seafuse_ros")
    },
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="SeaFuse developers",
    maintainer_email="dev@seafuse.example.com",
    description="SeaFuse bag tooling (record, play, info, import) and the sensor simulator (seafuse_bags), the ROS-free common helpers (seafuse_common) and the ROS plumbing every SeaFuse node uses: node base, converters, launcher, CLI (seafuse_ros).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "seafuse = seafuse_ros.cli:main",
            "sensor_tf_node = seafuse_ros.nodes.sensor_tf_node:main",
        ],
        "seafuse.cli": [
            "bag = seafuse_bags.cli_bag:add_parser",
            "sim = seafuse_bags.cli_sim:add_parser",
            "launch = seafuse_ros.launch:add_parser",
        ],
        "seafuse.nodes": ["sensor_tf_node = seafuse_ros.nodes.sensor_tf_node:SensorTfNode"],
    },
)
