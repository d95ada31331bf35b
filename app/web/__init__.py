"""The HTTP API (FastAPI; OpenAPI at ``/docs``) and the static page at ``/``.

:func:`~app.web.app.create_app` builds the app on a :class:`~app.lab.Lab`; ``deps`` holds
the dependencies (the lab, the change guard), ``schemas`` the request bodies and the
response schemas derived from the lab's records, ``errors`` the mapping of the lab's
domain errors to status codes, ``routers/`` one router per resource.
"""
