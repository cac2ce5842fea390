# Conda environment for `snakemake --sdm conda`: the package's dependencies. The package itself is
# not installed here: Snakemake copies this file into .snakemake/conda/ before it creates the
# environment, so a relative `pip: -e ../` would install from there, not from the repository (and
# fail). It is not needed: a `script:` job's preamble adds the Snakemake process's sys.path, where
# rules/common.smk put the workflow's src/, so the rules run the repository's code whichever Python
# runs them (tested with one that has the dependencies and not the package). This file is not
# tested with conda itself: no conda channel is reachable from the project's machines.
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - pip
  - pip:
      - torch==2.13.0
      - snakemake>=9,<10
      - pycolmap>=4,<5
      - opencv-contrib-python-headless>=4.9
      - onnxruntime>=1.17
      - open3d>=0.19
      - pymeshlab>=2023.12
      - pandas>=2.0
      - pillow>=10
      - pyyaml>=6
      - jsonschema>=4
      - tqdm>=4.66
      - imageio-ffmpeg>=0.5
      - numba>=0.60
      - matplotlib>=3.8
      - scikit-image>=0.22
      - scipy>=1.11
