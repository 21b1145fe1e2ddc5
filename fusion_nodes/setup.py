from setuptools import find_packages, setup

PACKAGE = "seafuse_fusion"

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
    description="SeaFuse fusion nodes: cross-modal matcher, RCF-Free radar-camera BEV detector and ICP aligner, each a plain core plus a thin ROS 2 node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "matcher_node = seafuse_fusion.nodes.matcher_node:main",
            "detector_node = seafuse_fusion.nodes.detector_node:main",
            "icp_node = seafuse_fusion.nodes.icp_node:main",
        ],
        "seafuse.cli": [
            "match = seafuse_fusion.matcher.cli:add_parser",
            "detect = seafuse_fusion.detector.cli:add_parser",
            "icp = seafuse_fusion.icp.cli:add_parser",
            "demo = seafuse_fusion.suite.demo:add_parser",
        ],
        "seafuse.nodes": [
            "matcher_node = seafuse_fusion.nodes.matcher_node:MatcherNode",
            "detector_node = seafuse_fusion.nodes.detector_node:DetectorNode",
            "icp_node = seafuse_fusion.nodes.icp_node:IcpNode",
        ],
    },
)
