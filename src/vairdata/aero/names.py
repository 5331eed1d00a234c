"""Names of control deflections in the data contract.

For a JSBSim model the contract name of a control comes from the ``fcs/`` property
its aerodynamics read: drop ``fcs/`` and a trailing ``-pos-rad`` or ``-rad``; hyphens
become underscores; prefix ``delta_``.
"""

from __future__ import annotations


def control_name_from_property(prop: str) -> str:
    """Contract column name of a JSBSim ``fcs/`` property.

    Examples
    --------
    >>> control_name_from_property("fcs/elevator-pos-rad")
    'delta_elevator'
    >>> control_name_from_property("fcs/left-aileron-pos-rad")
    'delta_left_aileron'
    >>> control_name_from_property("fcs/flaperon-mix-rad")
    'delta_flaperon_mix'
    """
    name = prop.strip()
    if name.startswith("fcs/"):
        name = name[len("fcs/") :]
    for suffix in ("-pos-rad", "-rad"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    name = name.replace("-", "_").replace("/", "_").replace("[", "_").replace("]", "")
    return f"delta_{name}"
