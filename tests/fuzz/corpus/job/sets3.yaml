--set dem=tiles/*
--set solver={method: alg, r1: 2, on_no_convergence: fail}
time: {end: 90s}
