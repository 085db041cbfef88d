# Replay test graph: /in -> relay -> /mid; /mid + /b -> combiner -> /out.
# Two chained processes, one of which joins two topics.
nodes:
  - executable: modelcap-test-relay
    name: relay
    remaps:
      in: /in
      out: /mid
  - executable: modelcap-test-combiner
    name: combiner
    remaps:
      a: /mid
      b: /b
      out: /out
