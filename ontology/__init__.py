"""The bundled size ontologies (package data)."""

from importlib.resources import files
from pathlib import Path

#: The 60-class KMi size ontology, OWL 2 DL in Turtle.
KMI_ONTOLOGY = Path(str(files(__name__).joinpath("kmi-size.ttl")))
#: The qualitative size vocabulary that every built ontology starts from.
VOCABULARY = Path(str(files(__name__).joinpath("vocabulary.ttl")))
