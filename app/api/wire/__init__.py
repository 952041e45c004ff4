"""Wire models: the named shapes of the REST answers that were plain dicts, and the rules
that name every operation and schema in ``/openapi.json`` (``openapi.py``).

A client generated from the schema (openapi-python-client) gets a class of its own for
each of them instead of ``Any`` or a name built from the route. Each model allows keys it
does not list (``extra="allow"``) and its routes send only the keys the service gave
(``response_model_exclude_unset``), so what clients receive is what they received before;
tests/app/api/test_wire_models.py checks that every key a real run gives is listed.
"""
