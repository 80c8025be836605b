from setuptools import Extension, find_packages, setup

package_name = "prosody_audio"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # compiled inner loops of the pitch tracker (plain C99, no dependencies); optional: without a C
    # compiler the package falls back to its numpy/Python path, which computes the same
    ext_modules=[Extension("prosody_audio._kernels", ["prosody_audio/_kernels.c"], optional=True)],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    # data files that live inside the Python package (skeleton maps, default models)
    package_data={package_name: ["data/*", "data/**/*"]},
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Gesture pipeline maintainers",
    maintainer_email="maintainers@gesture-robotics.org",
    description="See package.xml",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "prosody_node = prosody_audio.prosody_node:main",
            "prosody-extract = prosody_audio.cli:main",
        ],
    },
)
