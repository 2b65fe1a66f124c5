# An image-regression suite for `cgrender regress` (format: docs/regress.md).
#   cgrender regress examples/regress/suite.yaml --html /tmp/report --junit /tmp/report.xml
# References live in refs/ beside this file; recreate them (after looking at the report)
# with --update.
name: examples
defaults:
  options: {width: 96, height: 72, seed: 1}
  tolerance: {min_psnr: 40, max_frac: 0.005}
scenes:
  - scene: ../../scenes/showcase.yaml
  - scene: ../../scenes/shading_modes.yaml
    name: shading-flat
    options: {shading: flat}
  - scene: ../../scenes/whitted.yaml
    backend: trace
    options: {spp: 2}
  - scene: ../../scenes/cornell_box.yaml
    backend: trace
    options: {spp: 1, width: 64, height: 64}
    tolerance: {min_psnr: 35, max_frac: 0.01}
