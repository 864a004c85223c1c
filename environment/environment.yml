# Conda environment for gptd3. The pip section installs the same exact pins as
# environment/requirements.txt (the single list of direct dependencies).
name: gptd3
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r requirements.txt
      - -c constraints.txt
      - -e ..
