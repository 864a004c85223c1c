# Conda environment for gptd3. The pip section installs the same exact pins as
# environment/requirements.txt (the single list of direct dependencies). After creating it, install rliable
# without its declared arch<8: pip install --no-deps -r environment/requirements-nodeps.txt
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
