# Two studios side by side on one PC: each group gives its nodes and topics a namespace,
# so /studio_a/camera/front/image and /studio_b/camera/front/image never meet.
args:
  - name: source
    default: synthetic
group:
  - namespace: /studio_a
    include:
      - file: studio.yaml
        args: {source: $(arg source), out_dir: /tmp/modelcap/studio_a}
  - namespace: /studio_b
    include:
      - file: studio.yaml
        args: {source: $(arg source), views: "front,back", out_dir: /tmp/modelcap/studio_b}
