"""The physics of the collapsible channel: the spine-mapped mesh, the fluid and beam weak forms,
the effects that make up the residual (channel.effects), observables and energy budget
(docs/MODEL.md).  bifurc.channel.Channel is the way in for users."""
