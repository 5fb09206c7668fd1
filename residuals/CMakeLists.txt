# residuals
