from glob import glob

from setuptools import find_packages, setup

package_name = "gesture_bringup"
# The launch and parameter files stay in the repository's top-level launch/ and config/ folders (one place
# to edit); they are installed from there, by paths relative to this folder.
TOP = "../../"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", sorted(glob(TOP + "launch/*.launch.py"))),
        ("share/" + package_name + "/config", sorted(glob(TOP + "config/*.yaml"))),
        ("share/" + package_name + "/config/controllers", sorted(glob(TOP + "config/controllers/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Gesture pipeline maintainers",
    maintainer_email="maintainers@gesture-robotics.org",
    description="See package.xml",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "run_graph = gesture_bringup.run_graph:main",
            "gesture-compare = gesture_bringup.compare_cli:main",
            "gesture-bag-lockstep = gesture_bringup.lockstep:main",
        ],
    },
)
