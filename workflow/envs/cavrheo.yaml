# Software of every rule, for `snakemake --use-conda` (by default the workflow runs in
# the environment `pip install -e .` made). The project itself is installed from the
# repository root.
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - numpy>=1.26
  - scipy>=1.12
  - pandas>=2.1
  - py-opencv>=4.9
  - scikit-image>=0.22
  - scikit-fem>=10
  - av>=12
  - imageio-ffmpeg>=0.5
  - matplotlib-base>=3.8
  - pyyaml>=6
  - jsonschema>=4
  - pip
  - pip:
      - -e ../..
