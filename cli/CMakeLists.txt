# The modelcap command (added with the graph middleware).
