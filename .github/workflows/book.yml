# Test the package and the book on every push and pull request; on main,
# publish the strictly built book (_build/html) to the repository's GitHub
# Pages site. The test job runs the same command as a local machine
# (`make test`) in a Debian 12 container with Python 3.11, as root, so the
# Makefile's `sysdeps` target installs the system packages with apt-get.
name: book

on:
  push:
  pull_request:
  workflow_dispatch:

permissions:
  contents: read

concurrency:
  group: book-${{ github.ref }}
  cancel-in-progress: ${{ github.ref != 'refs/heads/main' }}

jobs:
  test:
    runs-on: ubuntu-latest
    timeout-minutes: 240
    container:
      image: python:3.11-bookworm
      # Chromium (the browser check) needs more shared memory than Docker's 64 MB
      options: --shm-size=2g
    env:
      PYTHON: python3.11
    steps:
      - uses: actions/checkout@v4
      - name: make test (unit tests, strict book build, wheel check, per-chapter output and browser checks)
        run: make test REPOSITORY_URL=${{ github.server_url }}/${{ github.repository }}
      - name: Keep the built book for the Pages deployment
        if: github.event_name == 'push' && github.ref == 'refs/heads/main'
        uses: actions/upload-pages-artifact@v3
        with:
          path: _build/html

  pages:
    if: github.event_name == 'push' && github.ref == 'refs/heads/main'
    needs: test
    runs-on: ubuntu-latest
    permissions:
      pages: write
      id-token: write
    environment:
      name: github-pages
      url: ${{ steps.deployment.outputs.page_url }}
    concurrency:
      group: pages
      cancel-in-progress: false
    steps:
      - name: Publish _build/html to GitHub Pages
        id: deployment
        uses: actions/deploy-pages@v4
