from setuptools import find_packages, setup

PACKAGE = "seafuse_recon"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={PACKAGE: ["py.typed", "**/*.pt", "**/*.json", "**/*.yaml", "**/*.cpp"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="SeaFuse developers",
    maintainer_email="dev@seafuse.example.com",
    description="SeaFuse incremental NeRF/SDF reconstruction: hash-grid fields, samplers, renderers, losses, trainer core and the ROS 2 trainer node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recon_trainer = seafuse_recon.nodes.trainer_node:main",
        ],
        "seafuse.cli": ["recon = seafuse_recon.cli:add_parser"],
        "seafuse.nodes": ["recon_trainer = seafuse_recon.nodes.trainer_node:ReconTrainerNode"],
    },
)
