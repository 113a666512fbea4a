"""The sections of the campaign report, one module each: what its template shows, as plain data
(``*_data``), and the section rendered alone (``*_section``).

========================= =============================================================
module                    section (template)
========================= =============================================================
:mod:`.certificate`       the report's ID, the raw input files, the air's conditions
:mod:`.summary`           the certificate summary that opens the page (``summary.html.j2``)
:mod:`.signoff`           the rest of the certificate: who, the tracker, the decision, the
                          files for the controller, the signatures (``signoff.html.j2``)
:mod:`.decision`          the decision rule and the statement of conformity (``rule.html.j2``)
:mod:`.campaign`          the campaign's facts and sessions (``campaign.html.j2``)
:mod:`.parameters`        the identified parameters (``parameters.html.j2``)
:mod:`.fits`              fit quality (``fits.html.j2``)
:mod:`.outliers`          the rejected shots (``outliers.html.j2``)
:mod:`.endeffector`       groups 5 and 6 (``endeffector.html.j2``)
:mod:`.iso`               ISO 9283 (``iso.html.j2``)
:mod:`.uncertainty`       the predicted position uncertainty (``uncertainty.html.j2``)
:mod:`.method`            method and traceability (``method.html.j2``)
========================= =============================================================

:mod:`calib.report.html` puts them together into the page; :mod:`calib.report.formatting`
holds the formatting rules they share. This package's ``__init__`` imports nothing, so that
importing one section does not import the others.
"""
