# Conda environment for `snakemake --sdm conda` on a cluster. The package itself is installed
# from the repository (pip -e), so the rules run the same code as the README's venv.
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
      - -e ../
