# A demo sweep: python scripts/sweep.py sweeps/demo.yaml, then python scripts/sweep.py --report sweeps/demo.yaml
# Relative paths are relative to this file's folder (sweeps/): outputs go to sweeps/demo/.
out: demo
meshes: [../assets/spot.obj, "../assets/*.obj"]   # the repository's test meshes; spot.obj is matched twice: rendered once
techniques: [shadow-map, shadow-volume, ssao+shadow-map]
sizes: [320x240]
lights: ["default", "sun:elev=30 point:elev=60:dist=3"]   # a rig: "default" (3 spots), "default:N", or --light specs
settings:   # setting names as in the sidecar
  # fixed-size maps, so the size matters (screen-matched maps, the default, never reach a 512 or 2048 cap at 320x240)
  shadow-map: {resolution: [fixed], size: [512, 2048], filter: [pcf, pcss]}
  shadow-volume: {casters: [both, auto]}
fidelity: true   # mismatch, interior mismatch (shadows), AO MAE and correlation against the ray-cast oracle
