add_subdirectory(toy)
add_subdirectory(eval)
add_subdirectory(train)
add_subdirectory(lab)
