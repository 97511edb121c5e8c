# API reference and guides: `make docs` builds them into site/ with `mkdocs build --strict`.
site_name: surfwbn
site_description: Wasserstein blue-noise sampling of surfaces (Qin et al. 2017)
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
  navigation_depth: 3
# the user guide is the README, put in by the hook, which makes its links (relative to the
# repository root) relative to the docs folder
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
  sphinx_roles.py
nav:
  - Home: index.md
  - User guide: guide.md
  - Design: design.md
  - Gallery: gallery.md
  - API reference:
      - surfwbn: api/surfwbn.md
      - surfwbn.sampler: api/sampler.md
      - surfwbn.mesh: api/mesh.md
      - surfwbn.pointcloud: api/pointcloud.md
      - surfwbn.transport: api/transport.md
      - surfwbn.analysis: api/analysis.md
      - surfwbn.apps: api/apps.md
      - surfwbn.render: api/render.md
      - surfwbn.exchange, surfwbn.convert: api/exchange.md
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # static analysis (griffe): nothing is imported
          paths: ["."]
          options:
            # the docstrings' Sphinx roles as links, .. math:: blocks as code
            extensions:
              - docs/sphinx_roles.py:SphinxRoles
            docstring_style: numpy
            docstring_section_style: list
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
validation:
  nav:
    omitted_files: warn
  links:
    not_found: warn
    anchors: warn
