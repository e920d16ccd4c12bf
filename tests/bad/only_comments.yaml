# a task file with nothing in it
# but comments
