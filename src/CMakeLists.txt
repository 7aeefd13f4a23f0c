# The layers of docs/architecture.md, lowest first: each src/<layer>/CMakeLists.txt defines the
# library adpilot_<layer> with adpilot_add_layer (cmake/layers.cmake), naming the layers it may
# include; a layer can only name layers defined before it.
foreach(layer alloc math model adp ident follow safety estimation actuation control hal drivers telemetry runtime
              sim experiments)
  add_subdirectory(${layer})
endforeach()
