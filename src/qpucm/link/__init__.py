"""The robot link: a versioned TCP protocol, a simulated robot server and a controller client.

``protocol`` (frames and messages, spec in ``docs/link-protocol.md``), ``server``
(:class:`SimServer`, ``qpucm serve-sim``) and ``client`` (:class:`LinkClient`, :func:`drive`,
``qpucm drive``).
"""
