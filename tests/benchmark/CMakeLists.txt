# benchmark programs (not tests)
