"""A request's options against the server's rules: the caps, and one rule for options that
cannot take effect.

The rule (docs/api.md, "Options"): an option the request *sent* that cannot take effect is
refused with 422 ``option_not_applicable`` naming it, because nothing a client sends is
silently dropped -- a foveated-search option with ``method=full``, ``scale_factor`` with
a detector that has no pyramid step. Options left unset are never refused. Every 422
carries ``details`` (``loc``, ``msg``, ``type``), as the framework's own validation errors do.
"""

from __future__ import annotations

from typing import Awaitable, Callable, Collection, TypeVar

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError

from ..engine.served import accepts_scale_factor
from ..eye.results import FULL, SearchOptions
from .errors import ApiError
from .schemas import DetectParams
from .upload import single_values
from .state import ServiceState

P = TypeVar("P", bound=DetectParams)


def query_options(model: type[P]) -> Callable[[Request], Awaitable[P]]:
    """The dependency that reads a route's options from its query string.

    One pydantic validation of the query's ``dict``, instead of FastAPI's query-model
    path, which inspects every field's annotation again on every request (about half of
    the HTTP layer's time per request in a profile; loadtests/README.md, "Overhead"). The
    errors are FastAPI's own (:class:`RequestValidationError`, ``loc`` ``["query",
    name]``), so they answer the same 422 ``validation_error`` with ``details``; the
    parameters are documented by :func:`service.api.openapi.query_parameters`.
    """

    async def parse(request: Request) -> P:
        try:
            return model.model_validate(single_values(request.query_params.multi_items(), "query"))
        except ValidationError as e:
            raise RequestValidationError(
                [{**err, "loc": ("query", *err["loc"])} for err in e.errors(include_url=False)]
            ) from None

    return parse


FOVEATED_ONLY = ("policy", "max_fixations", "confidence", "deadline_ms", "fallback", "seed", "reconstruction",
                 "prior_box", "prior_cell")
"""Options only the foveated search (``method=mipomdp``) can use: sent with ``method=full``
they answer 422 ``option_not_applicable`` (the full scan has no policy, no fixations to
cap, no stop rule, no fallback and nothing random). ``trace``/``belief`` are not among
them: a full scan's trace is answered, and it is empty."""

OPTION_NOT_APPLICABLE = "option_not_applicable"
"""The error code of an option the request sent that cannot take effect."""


def _loc(option: str, query: Collection[str]) -> list[str]:
    """A detail's ``loc``: ``["query", name]`` for a query parameter, else ``["body",
    name]`` (a form field or a JSON key: these checks run after the merge)."""
    return ["query" if option in query else "body", option]


def not_applicable(option: str, why: str, query: Collection[str] = ()) -> ApiError:
    """422 ``option_not_applicable``: ``option`` was sent but cannot take effect (nothing a
    client sends is silently dropped)."""
    return ApiError(
        422, OPTION_NOT_APPLICABLE, f"{option} does not apply {why} (leave {option} unset)",
        details=[{"loc": _loc(option, query), "msg": f"does not apply {why}", "type": OPTION_NOT_APPLICABLE}],
    )


def over_cap(option: str, cap: float, query: Collection[str] = ()) -> ApiError:
    """422 ``validation_error`` for an option above the server's cap, with its ``details``."""
    msg = f"must be <= {cap:g} (this server's limit)"
    return ApiError(
        422, "validation_error", f"{option}: {msg}",
        details=[{"loc": _loc(option, query), "msg": msg, "type": "less_than_equal"}],
    )


def check_applicable(params: DetectParams, detector: str, query: Collection[str] = ()) -> None:
    """Refuse the options the request sent that cannot take effect (one rule: 422
    ``option_not_applicable``, naming the option): the foveated-only ones
    (:data:`FOVEATED_ONLY`) with ``method=full``, and ``scale_factor`` with a detector
    that has no pyramid step (``cnn``). Options left unset are never refused."""
    sent = params.model_fields_set
    if params.method == FULL:
        for option in FOVEATED_ONLY:
            if option in sent:
                raise not_applicable(option, "to method=full (the whole-image scan)", query)
    if params.scale_factor is not None and not accepts_scale_factor(detector):
        raise not_applicable("scale_factor", f"to detector={detector}, which has no pyramid step (only haar has one)", query)


def search_options(
    params: DetectParams, state: ServiceState, force_trace: bool = False, query: Collection[str] = ()
) -> SearchOptions:
    """The engine's options for a request, within the server's limits (422
    ``validation_error`` with ``details`` beyond them; ``query``: the names sent as query
    parameters, for the details' ``loc``)."""
    s = state.settings
    if params.max_fixations > s.max_fixations_limit:
        raise over_cap("max_fixations", s.max_fixations_limit, query)
    if params.max_faces > s.max_faces_limit:
        raise over_cap("max_faces", s.max_faces_limit, query)
    deadline = params.deadline_ms if params.deadline_ms is not None else s.default_deadline_ms
    if deadline is not None and s.max_deadline_ms is not None and deadline > s.max_deadline_ms:
        raise over_cap("deadline_ms", s.max_deadline_ms, query)
    try:
        return SearchOptions(
            policy=params.policy,
            confidence=params.confidence,
            max_fixations=params.max_fixations,
            deadline_ms=deadline,
            max_faces=params.max_faces,
            fallback=params.fallback,
            seed=params.seed,
            trace=params.trace or force_trace,
            belief=params.belief,
        )
    except ValueError as e:
        raise ApiError(422, "validation_error", str(e), details=[{"loc": [], "msg": str(e), "type": "value_error"}]) from None
