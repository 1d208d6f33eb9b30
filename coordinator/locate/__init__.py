"""``vlpnet locate``: single-receiver pose estimation over SNRs, with its summary, figures and
recording."""
