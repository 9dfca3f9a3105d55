"""Knowledge-base access, quantisation, prediction selection and validation.

Plain Python over numpy and pyoxigraph: nothing here imports the HTTP stack.
"""
