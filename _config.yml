# Jupyter Book 1.x configuration (Sphinx-based). Build: make book
title: "lfdtext: Robot Learning from Demonstration"
author: "the lfdtext developers"
copyright: "2026, the lfdtext developers"
logo: ""
only_build_toc_files: true
exclude_patterns:
  - _build
  - .venv
  - data
  - tests
  - benchmarks
  - lfdtext
  - "**/.ipynb_checkpoints"
  - .pytest_cache
  - "**/.pytest_cache"
  - .github
  - README.md

execute:
  execute_notebooks: force
  timeout: 1200
  allow_errors: false
  stderr_output: remove-warn

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist
    - substitution

bibtex_bibfiles:
  - book/references.bib

# No `repository:` entry: the book links to no source repository (all three
# repository buttons are off), so it names none; add one here, with the
# buttons, once the repository's public address is settled.
html:
  use_issues_button: false
  use_repository_button: false
  use_edit_page_button: false
  extra_footer: ""
  home_page_in_navbar: true
  favicon: _static/favicon.svg

launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  thebe: false

sphinx:
  local_extensions:
    lfdtext_book: book/_ext
    lfdtext_api: book/_ext
    lfdtext_parallel: book/_ext
  extra_extensions:
    - sphinx.ext.autodoc
    - numpydoc
    - sphinx.ext.autosummary
    - sphinx.ext.viewcode
  config:
    mathjax_path: ../mathjax/tex-mml-chtml.js
    html_extra_path: ["book/_extra"]
    math_numfig: true
    numfig: true
    math_eqref_format: "({number})"
    bibtex_reference_style: author_year
    bibtex_default_style: lfdtext
    # one search box: the header's (the sidebar's field is left out)
    html_sidebars:
      "**": ["navbar-logo.html", "icon-links.html", "sbt-sidebar-nav.html"]
    # Each parameter is listed once, by numpydoc from the docstring (which
    # gives a type for 683 of the 702 documented parameters); the annotations
    # are not repeated as a second list ("description" did that: 639 lists
    # for 557 entries, 205 entries with two, 438 types "(Any)"). From the
    # annotations (never "Any"), book/_ext/lfdtext_api.py types an entry
    # written without a type, and lists the parameters of a function that
    # documents none.
    autodoc_typehints: none
    autodoc_member_order: bysource
    # the page contents list the sections; each page's table lists its objects
    toc_object_entries: false
    # numpydoc renders the docstrings; it gives each docstring's reference
    # labels ("[1]_") their own names, so many docstrings on one API page
    # can each cite their own [1]
    numpydoc_show_class_members: false
    numpydoc_class_members_toctree: false
    autosummary_generate: true
    # The modules of the API reference (book/api), in the order of its pages.
    # An object is documented once: under the module that defines it if that
    # module is listed, otherwise under the first listed module exporting it.
    lfdtext_api_modules:
      - lfdtext.datasets
      - lfdtext.base
      - lfdtext.validation
      - lfdtext.persistence
      - lfdtext.mixture
      - lfdtext.gaussian
      - lfdtext.gmr
      - lfdtext.quantum
      - lfdtext.tpgmm
      - lfdtext.dsgmr
      - lfdtext.gp
      - lfdtext.kernels
      - lfdtext.dmp
      - lfdtext.align
      - lfdtext.planar
      - lfdtext.approximators
      - lfdtext.pibb
      - lfdtext.viapoint
      - lfdtext.viapoint.grid
      - lfdtext.sweep
      - lfdtext.robot
      - lfdtext.robot.model
      - lfdtext.robot.ik
      - lfdtext.robot.workspace
      - lfdtext.robot.excitation
      - lfdtext.robot.simulation
      - lfdtext.robot.impedance
      - lfdtext.robot.animation
      - lfdtext.robot.timing
      - lfdtext.writing
      - lfdtext.writing.demonstrations
      - lfdtext.writing.segmentation
      - lfdtext.writing.strokes
      - lfdtext.writing.compound
      - lfdtext.writing.composition
      - lfdtext.writing.kinematics
      - lfdtext.writing.tp_strokes
      - lfdtext.writing.layout
      - lfdtext.writing.playback
      - lfdtext.writing.teaching
      - lfdtext.writing.library_cache
      - lfdtext.writing.ink
      - lfdtext.writing.hands
      - lfdtext.experiments
      - lfdtext.experiments.gmm
      - lfdtext.experiments.gmr
      - lfdtext.experiments.qgmr_experiments
      - lfdtext.experiments.rigid_body_dynamics
      - lfdtext.experiments.multitask_gp
      - lfdtext.experiments.writing
      - lfdtext.experiments.real_hands
      - lfdtext.experiments.tpgmm
      - lfdtext.experiments.tp_writing
      - lfdtext.experiments.dsgmr
      - lfdtext.experiments.approximators
      - lfdtext.experiments.pibb
      - lfdtext.cli
      - lfdtext
    # public objects of a private module that the listed module uses
    # without exporting them by name
    lfdtext_api_extra_members:
      lfdtext.mixture: [BaseMixture]
    nb_execution_show_tb: true
    nb_merge_streams: true
    nb_render_markdown_format: myst
    suppress_warnings: ["mystnb.unknown_mime_type"]
    html_show_sourcelink: false
    # No intersphinx offline: Python cross-references to numpy/scipy types
    # (and numpydoc type phrases such as "ndarray of shape (N, D)") cannot
    # resolve, so they are exempt from nitpicky mode; a reference into the
    # lfdtext namespace must resolve, or the strict build fails.
    nitpick_ignore_regex:
      - ["py:.*", "(?!lfdtext\\.).*"]
