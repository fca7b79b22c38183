"""``env-registration``: a registered env's facts, read from gymnasium's registry when the docs build.

    ```{env-registration} CrawlerStep-v0
    ```

renders a table of the id's entry points, episode limit and registered keyword arguments, so that an env page
cannot drift from ``crawler_gym._register_envs``. A keyword whose value is a module-level constant of
``crawler_gym.envs`` (``EVERYTHING_TOGETHER``) is shown by that constant's name, linked to its documentation.
"""

from __future__ import annotations

import importlib

import gymnasium as gym
from docutils import nodes
from sphinx import addnodes
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

#: Modules whose constants name a registered keyword's value.
CONSTANT_MODULES = ("crawler_gym.envs.randomization",)


def _code(text: str) -> nodes.literal:
    return nodes.literal(text, text)


def _xref(reftype: str, target: str) -> addnodes.pending_xref:
    """A Python cross-reference shown as the target's last name, as ``:py:class:`~target``` would."""
    ref = addnodes.pending_xref("", refdomain="py", reftype=reftype, reftarget=target, refexplicit=False)
    ref += _code(target.rsplit(".", 1)[-1])
    return ref


def _entry_point(value: object) -> addnodes.pending_xref:
    """``module:Class`` as a cross-reference to the class."""
    module, _, name = str(value).partition(":")
    return _xref("class", f"{module}.{name}")


def _kwarg_value(value: object) -> nodes.Node:
    """A registered keyword's value: the name of the constant it is, or its repr."""
    for module_name in CONSTANT_MODULES:
        module = importlib.import_module(module_name)
        for name, constant in vars(module).items():
            if name.isupper() and constant is value:
                return _xref("data", f"{module_name}.{name}")
    return _code(repr(value))


def _table(rows: list[tuple[str, list[nodes.Node]]]) -> nodes.table:
    table = nodes.table(classes=["env-registration"])
    group = nodes.tgroup(cols=2)
    table += group
    group += nodes.colspec(colwidth=1)
    group += nodes.colspec(colwidth=4)
    body = nodes.tbody()
    group += body
    for key, value in rows:
        row = nodes.row()
        row += nodes.entry("", nodes.paragraph(key, key))
        row += nodes.entry("", nodes.paragraph("", "", *value))
        body += row
    return table


class EnvRegistration(SphinxDirective):
    """The registry entry of one env id as a two-column table."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        import crawler_gym  # noqa: F401  (registers the ids)

        env_id = self.arguments[0]
        if env_id not in gym.registry:
            raise self.error(f"{env_id} is not a registered env id")
        spec = gym.registry[env_id]
        kwargs: list[nodes.Node] = []
        for key, value in spec.kwargs.items():
            kwargs += [nodes.Text(", ")] if kwargs else []
            kwargs += [_code(f"{key}="), _kwarg_value(value)]
        rows = [
            ("single env", [_code(f'gym.make("{env_id}")'), nodes.Text(": "), _entry_point(spec.entry_point)]),
            (
                "vector env",
                [
                    _code(f'gym.make_vec("{env_id}", num_envs=N)'),
                    nodes.Text(": "),
                    _entry_point(spec.vector_entry_point),
                ],
            ),
            ("episode limit", [_code(f"max_episode_steps={spec.max_episode_steps}")]),
            ("registered keyword arguments", kwargs or [nodes.Text("none")]),
        ]
        return [_table(rows)]


def setup(app: Sphinx) -> dict[str, object]:
    app.add_directive("env-registration", EnvRegistration)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
