# The project documentation: `mkdocs build --strict` (tools/test.sh runs it, so a broken link, a
# missing page or a page left out of the navigation fails the tests). Preview: `mkdocs serve`.
site_name: AUV autopilot
site_description: Saturated adaptive backstepping autopilot for underactuated AUVs, with MAVLink, CAN and an FMI plant
docs_dir: docs
strict: true
theme:
  name: mkdocs
  navigation_depth: 3
  highlightjs: false  # it loads from a CDN; the site works offline without it

# Every link check MkDocs has, raised to a warning (and so, with --strict, to an error).
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition

nav:
  - Home: index.md
  - Architecture: architecture.md
  - Controller:
      - The controller: controller.md
      - "Currents, limits and noise: extensions beyond the paper": controller-current.md
      - "The PID baseline": pid.md
  - User guides:
      - Running the daemon: guides/daemon.md
      - Missions: guides/missions.md
      - Software in the loop: guides/sil.md
      - "DroneCAN actuators: stock ESCs and servos": guides/dronecan.md
      - The plant FMU: guides/fmu.md
      - "The ocean and the vehicle as they are": guides/ocean.md
      - Robustness campaigns: guides/campaigns.md
      - Adding your own vehicle: guides/adding-a-vehicle.md
      - Tests on a kernel SocketCAN: guides/testing.md
      - "Performance: what a tick costs and what stalls it": guides/performance.md
  - Vehicles:
      - "The paper's AUV": vehicles/paper.md
      - REMUS 100 class torpedo: vehicles/remus100.md
  - Reference:
      - MAVLink support: reference/mavlink.md
      - Parameters: reference/parameters.md
      - CAN protocol: reference/can.md
