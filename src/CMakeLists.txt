# The product layers, in dependency order (docs/architecture.md; scripts/check_layers.py checks
# every include against this graph):
#   core <- geometry <- io <- model <- sampling <- edit
#           geometry <- render <- texture <- edit
#   api (the public library, include/vecset/) over edit and texture, linked privately.
add_subdirectory(core)
add_subdirectory(geometry)
add_subdirectory(io)
add_subdirectory(render)
add_subdirectory(model)
add_subdirectory(sampling)
add_subdirectory(texture)
add_subdirectory(edit)
add_subdirectory(api)
# The research tier (toy world, training, evaluation and benchmarks, the research commands): it may
# use every product layer; no product layer includes it.
add_subdirectory(research)
