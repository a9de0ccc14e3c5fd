# Offline work on the model: the CNN trainer, the evaluator (the seed paper's
# Table I) and the Allan fit. The tools and tests link it; gyrod does not.
add_library(gyrod_lab STATIC
  allan.cpp
  cnn_train.cpp
  evaluation.cpp
  figures.cpp
  plot.cpp
  sim_boots.cpp
  weights_file.cpp
)
add_library(gyrod::lab ALIAS gyrod_lab)
target_link_libraries(gyrod_lab PUBLIC gyrod::model Threads::Threads)
