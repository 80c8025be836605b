# rosdep keys the project needs that ros/rosdistro does not define (checked against rosdep/python.yaml at
# ros/rosdistro 8468e88, 2026-08-22): pip packages, named like rosdistro's own "-pip" keys. Every other key
# in the package.xml files is rosdistro's. Register this file once, then `rosdep install` resolves them:
#   echo "yaml file://$PWD/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-gesture.list && rosdep update
python3-hmmlearn-pip:
  debian:
    pip:
      packages: [hmmlearn]
  ubuntu:
    pip:
      packages: [hmmlearn]
python3-crfsuite-pip:
  debian:
    pip:
      packages: [python-crfsuite]
  ubuntu:
    pip:
      packages: [python-crfsuite]
python3-threadpoolctl-pip:
  debian:
    pip:
      packages: [threadpoolctl]
  ubuntu:
    pip:
      packages: [threadpoolctl]
python3-imageio-ffmpeg-pip:
  debian:
    pip:
      packages: [imageio-ffmpeg]
  ubuntu:
    pip:
      packages: [imageio-ffmpeg]
python3-praat-parselmouth-pip:
  debian:
    pip:
      packages: [praat-parselmouth]
  ubuntu:
    pip:
      packages: [praat-parselmouth]
