from glob import glob

from setuptools import find_packages, setup

package_name = "mrr_description"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/modules", glob("modules/*.xacro") + glob("modules/*.yaml")),
        ("share/" + package_name + "/assemblies", glob("assemblies/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="MRR developers",
    maintainer_email="mrr-dev@example.com",
    description="Modular robot description: xacro macros per MRR module type and one assembly file per arm.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
