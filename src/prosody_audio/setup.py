from setuptools import Extension, find_packages, setup

try:  # deprecated in setuptools; the venv's (Python 3.11's bundled 65.5) has it, a newer one may not
    from setuptools.command import easy_install
except ImportError:  # then the standard console scripts (about 0.1 s slower to start)
    easy_install = None

package_name = "prosody_audio"


if easy_install is not None and hasattr(easy_install, "ScriptWriter"):
    class DirectEntryScripts(easy_install.ScriptWriter):
        """Console scripts that import their function directly.  setuptools' own scripts look the entry point
        up with importlib.metadata, which scans every sys.path entry: about 0.1 s of CPU on each start of
        `prosody-extract` here (a third of its start-up)."""

        @classmethod
        def get_args(cls, dist, header=None):
            if header is None:
                header = cls.get_header()
            for name, entry in dist.get_entry_map("console_scripts").items():
                cls._ensure_safe_name(name)
                function = entry.attrs[0]
                text = (f"import sys\n\nfrom {entry.module_name} import {function}\n\n"
                        f"if __name__ == \"__main__\":\n    sys.exit({function}())\n")
                yield from cls._get_script_args("console", name, header, text)

    # develop (colcon --symlink-install) and install_scripts both write console scripts through best()
    easy_install.ScriptWriter.best = classmethod(lambda cls: DirectEntryScripts)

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
