# Table of contents (Jupyter Book 1.x)
format: jb-book
root: book/intro
parts:
  - caption: The robot
    numbered: true
    chapters:
      - file: notebooks/robot
      - file: notebooks/rigid_body_dynamics
  - caption: "Part I: Gaussian mixtures"
    numbered: true
    chapters:
      - file: notebooks/gmm
      - file: notebooks/gmr
  - caption: "Part II: Quantum-statistical GMR"
    numbered: true
    chapters:
      - file: notebooks/density_matrices
      - file: notebooks/qgmr
      - file: notebooks/qgmr_experiments
  - caption: "Part III: Learning inverse dynamics"
    numbered: true
    chapters:
      - file: notebooks/gaussian_processes
      - file: notebooks/multitask_gp
  - caption: "Part IV: Writing Chinese characters"
    numbered: true
    chapters:
      - file: notebooks/writing_segmentation
      - file: notebooks/dmp_strokes
      - file: notebooks/writing_new_characters
      - file: notebooks/real_hands
      - file: book/recorder
  - caption: "Part V: Task-parameterised models"
    numbered: true
    chapters:
      - file: notebooks/tpgmm
      - file: notebooks/tp_writing
      - file: notebooks/dsgmr
  - caption: "Part VI: Policy improvement"
    numbered: true
    chapters:
      - file: notebooks/approximators
      - file: notebooks/pibb
  - caption: Reference
    chapters:
      - file: book/methods
      - file: book/reproducing
      - file: book/api/index
        sections:
          - file: book/api_vocabulary
          - file: book/api/datasets
          - file: book/api/foundations
          - file: book/api/mixtures
          - file: book/api/gmr
          - file: book/api/quantum
          - file: book/api/tpgmm
          - file: book/api/dsgmr
          - file: book/api/gp
          - file: book/api/dmp
          - file: book/api/approximators
          - file: book/api/pibb
          - file: book/api/viapoint
          - file: book/api/sweep
          - file: book/api/robot
          - file: book/api/robot_simulation
          - file: book/api/writing
          - file: book/api/writing_playback
          - file: book/api/experiments
          - file: book/api/experiments_gp
          - file: book/api/experiments_writing
          - file: book/api/experiments_tp
          - file: book/api/experiments_policy
          - file: book/api/cli
      - file: book/bibliography
