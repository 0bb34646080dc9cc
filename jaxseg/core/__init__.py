"""The pure JAX core: the parameter pytree (params), likelihood tables (tables), joint tables,
Bayes and smoothing on canvases (posterior), the Gaussian blur (blur). Functions of arrays and
parameters, jit-compiled, vmapped over objects and frames."""
