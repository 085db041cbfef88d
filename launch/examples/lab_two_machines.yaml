# A lab over two PCs. Start it on each PC with its machine name:
#   capture-pc$ modelcap launch launch/examples/lab_two_machines.yaml --machine capture
#   compute-pc$ modelcap launch launch/examples/lab_two_machines.yaml --machine compute
# The master runs on the capture PC; every node gets --master tcp://10.0.0.10:11411 and
# MODELCAP_HOST set to its machine's address.
args:
  - name: subject
    default: subject01
    description: name used for the exported files
machines:
  - name: capture
    address: 10.0.0.10
    master: true
    default: true
  - name: compute
    address: 10.0.0.11
nodes:
  - executable: modelcap-camera
    name: camera
    parameters: {source: device, views: [front=0, left=1, back=2, right=3], fps: 25}
    respawn: {delay: 1.0, backoff: 2.0, max_restarts: 10}
  - executable: modelcap-segmenter
    name: segmenter
group:
  machine: compute
  nodes:
    - executable: modelcap-feature-detector
      name: features
    - executable: modelcap-avatar-builder
      name: avatar_builder
    - executable: modelcap-tracker
      name: tracker
      respawn: true
    - executable: modelcap-exporter
      name: exporter
      required: true
      parameters: {out_dir: /data/capture/$(arg subject)}
      env: {OMP_NUM_THREADS: "2"}
